"""The robot's head behaviour: whom to follow, eye contact, directing a person's attention."""
