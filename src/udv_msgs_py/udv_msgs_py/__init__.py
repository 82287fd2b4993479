"""The topic contract: every topic's name, type, units, frame, rate, QoS and publisher, and the conversions between domain dataclasses and standard ROS 2 messages."""
