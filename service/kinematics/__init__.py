"""The arm's kinematic model (Pinocchio): what drivers, control, perception and the simulator
all look down to. It imports nothing of cableplug."""
