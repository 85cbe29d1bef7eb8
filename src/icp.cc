// Placeholder: owned by the icp work package; replaced by its implementation.
