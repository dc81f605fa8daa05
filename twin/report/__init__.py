"""What a run shows a person: ``report.html``, off-screen 3-D views and summary figures."""
