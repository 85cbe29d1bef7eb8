// Placeholder: owned by the raycast work package; replaced by its implementation.
