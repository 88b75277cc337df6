"""How a run is configured: parameter files read as rcl reads them, the typed values, the
rules over several parameters and the builder from values to core objects."""
