"""Lateral controllers: the paper's clothoid tracking controller, pure pursuit and Stanley."""
