"""Design problems: safe expressions, the YAML schema, the frozen Problem.  No solver, no files written."""
