"""The rig: compressibility correction, device drivers, simulators, digital twin, trial runner."""
