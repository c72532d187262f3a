"""The panels of the monitoring screen, one module per group; each logs its own entities."""
