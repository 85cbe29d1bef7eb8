// Placeholder: owned by the model_io work package; replaced by its tests.
