"""Building: from a YAML graph file to a compiled, checked Model."""
