DEFAULT_CASE = "leo-solar-array"
