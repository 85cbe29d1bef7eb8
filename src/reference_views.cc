// Placeholder: owned by the reference_views work package; replaced by its implementation.
