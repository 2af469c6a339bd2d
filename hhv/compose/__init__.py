"""The paper's composition operator (Definitions 3.1 and 3.2), built on the fly."""
