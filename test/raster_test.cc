// Placeholder: owned by the raster work package; replaced by its tests.
