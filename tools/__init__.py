"""Post-flight analysis: time histories, metrics, figures."""
