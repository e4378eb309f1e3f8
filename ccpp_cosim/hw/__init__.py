"""Hardware in the loop: the rig protocol, the link, the hardware proxy model, the rig emulator."""
