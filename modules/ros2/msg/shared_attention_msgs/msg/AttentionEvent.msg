# Attention started ("start") or ended ("end") on an element, at header.stamp.
std_msgs/Header header
string person
string kind          # start or end
string target
int32 target_id
