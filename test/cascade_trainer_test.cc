// Placeholder: owned by the cascade_trainer work package; replaced by its tests.
