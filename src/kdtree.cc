// Placeholder: owned by the kdtree work package; replaced by its implementation.
