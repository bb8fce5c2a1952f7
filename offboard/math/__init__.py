"""Pure math shared by the controllers, the plant and the link: rotations and projection."""
