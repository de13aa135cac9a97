# Add the plugin to the gradient study (merge into params.yaml, or into a profile file).
# By import path (examples/custom_estimator on PYTHONPATH):
gradient_study:
  estimators: [reinforce, reinforce_baseline, "pglab_custom_estimator:reinforce_constant_baseline"]
# or, after `pip install -e examples/custom_estimator`, by its entry-point name:
#   estimators: [reinforce, reinforce_baseline, reinforce_constant_baseline]
