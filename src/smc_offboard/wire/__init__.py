"""The offboard side on the wire: the pymavlink adapter, flight-mode encodings and what the
``.tlog`` carries besides MAVLink."""
