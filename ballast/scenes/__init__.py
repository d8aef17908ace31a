"""Engineering scenes: specimen generation, ballast box under cyclic load, sand penetration,
crushing test (builders used by the scene files in examples/ and by ``ballast demo``)."""
