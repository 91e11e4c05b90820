"""The service runtime: configuration, topics, the Zenoh bus, the service base, diagnostics, the
log bus, the launcher."""
