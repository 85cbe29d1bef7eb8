// Placeholder: owned by the roi_merge work package; replaced by its tests.
