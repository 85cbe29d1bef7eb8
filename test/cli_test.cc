// Placeholder: owned by the cli work package; replaced by its tests.
