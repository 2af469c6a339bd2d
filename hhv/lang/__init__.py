"""The spec language: grammar, parser to a syntax tree, loader, elaboration."""
