"""URDF files of the robots bundleimpact ships (installed as bundleimpact.robots)."""
