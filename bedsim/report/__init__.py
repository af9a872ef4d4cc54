"""What a collected tau* series says (`series`: threshold, slopes, ratios to the laws,
sensitivities) and the Markdown table that publishes it (`table`)."""
