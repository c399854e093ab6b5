"""The skinned human body: a rig asset exported from Anny, posed and skinned with numpy."""
