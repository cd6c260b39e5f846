"""What the robot does: the explore / avoid state machine and wheel kinematics (numpy)."""
