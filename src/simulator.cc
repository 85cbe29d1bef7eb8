// Placeholder: owned by the simulator work package; replaced by its implementation.
