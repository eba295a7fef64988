# A person's attentional object, as GEO decides it (Marin-Urias et al., Humanoids 2009).
# header.stamp: the source time of the head pose it was assessed on; header.frame_id: world.
std_msgs/Header header
string person        # REP-155 person id (its frames are face_<person>, gaze_<person>)
string target        # the attentional object's name; empty when none
string target_kind   # object, person or robot; empty when none
int32 target_id      # GEO element id; -1 when none
float32 watch        # Watch of the target (0 when none)
bool shared          # the robot sees the target too: the attention is shared
bool input_stale     # the head pose or the objects were too old to trust
Candidate[] candidates
