// Placeholder: owned by the haar_cascade work package; replaced by its tests.
