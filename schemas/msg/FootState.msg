# One foot of a legged robot at one control tick.
string name                     # leg name: FR, FL, RR, RL
bool contact                    # in contact with the ground
geometry_msgs/Vector3 force     # ground reaction force, world frame, N
geometry_msgs/Point position    # toe position, base frame, m
