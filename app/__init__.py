"""Views on the MPS engine: the Voila dashboard (`app.dashboard`) and the web page (`app.web`)."""
