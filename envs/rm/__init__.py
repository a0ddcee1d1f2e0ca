"""The worlds of the Reward Machines benchmark (Toro Icarte et al., JAIR 2022)."""


def published_map(world: str, index, other, other_name: str, maps, error: type[Exception]):
    """The published map ``index`` (default 0) of ``world``, or None when ``other`` (a
    map of the user's, keyword ``other_name``) is given instead.

    Raises:
        error: Both given, or an index outside the published maps.

    """
    if index is not None and other is not None:
        raise error(f"{world}: give map or {other_name}, not both")
    if other is not None:
        return None
    m = 0 if index is None else index
    if not (isinstance(m, int) and 0 <= m < len(maps)):
        raise error(f"{world}: map = {m!r}; the published maps are 0-{len(maps) - 1}")
    return maps[m]
