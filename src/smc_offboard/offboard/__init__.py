"""The offboard controller process: telemetry in, sliding-mode setpoints out, over MAVLink."""
