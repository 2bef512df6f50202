"""Motion capture: marker readers, joint-centre reconstruction, human joint angles."""
