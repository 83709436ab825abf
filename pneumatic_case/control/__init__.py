"""Control: the flatness-based controller built from the toolkit's inverse, and its C99 export run in the loop."""
