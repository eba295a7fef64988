# A request to the robot: direct the person's attention to a target (the robot looks at it,
# then back at the person). Served by the attention behaviour component when it runs.
std_msgs/Header header
string person        # whose attention to direct
string target        # an object name of the scenario
float32 timeout_s    # give up after this long (0: the behaviour's default)
