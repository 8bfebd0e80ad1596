raise ImportError("this plugin's own dependency is missing")
