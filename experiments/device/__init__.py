"""The offline GPU machine's transport: what a call carries there and brings back
(`transport`), its limits (`limits.toml`) and the scripts it runs there."""
