# Sensor plugins arrive with the sensors issue.
