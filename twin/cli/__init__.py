"""The ``twin`` command line (one sub-command group per stage)."""
