"""Small helpers every layer may use: array checks at the API boundary (:mod:`.arrays`) and
bounded TOML reading (:mod:`.tomlfile`)."""
