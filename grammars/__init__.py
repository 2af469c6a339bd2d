"""The hhv grammar, shipped in the wheel as the resource package ``hhv.grammars``."""
