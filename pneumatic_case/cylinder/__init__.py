"""The cylinder: its parameters, its (pseudo-)bond graphs (also from library parts), the hand-written reference equations and its inversion by the toolkit."""
