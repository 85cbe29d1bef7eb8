// Placeholder: owned by the metrics work package; replaced by its tests.
