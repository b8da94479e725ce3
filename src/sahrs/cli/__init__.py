"""The ``sahrs`` command line: thin wrappers that parse, convert units and call the library."""
