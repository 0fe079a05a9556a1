"""Aircraft, installed sensor units, pooled identification and sensor-model versions."""
