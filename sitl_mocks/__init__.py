"""sitl_mocks package."""
