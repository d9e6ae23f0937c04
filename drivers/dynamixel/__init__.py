"""Dynamixel Protocol 2.0: control table, packet codec and the dynamixel-sdk backend."""
