// Placeholder: owned by the template_matcher work package; replaced by its tests.
