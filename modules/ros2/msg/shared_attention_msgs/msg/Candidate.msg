# One element inside a person's attentional cone (GEO's perspective taking).
string name          # element name (an object of the scenario)
int32 element_id
float32 watch        # Pr_visible / Pr_desired, 0..1
int32 pr_visible     # pixels of the element in the person's view, occluders drawn
int32 pr_desired     # pixels of the element drawn alone
float32 angle_rad    # angle between the line of sight and the element
float32 dwell_progress  # 0..1 of the dwell time before it becomes the attentional object
