# All feet of a legged robot at one control tick.
std_msgs/Header header
FootState[] feet
