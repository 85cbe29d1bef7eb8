// Placeholder: owned by the svg work package; replaced by its tests.
