"""
Opening rosbag2 bags for reading: bag directories, bare storage files, killed recorders.

Reads what ``bag_recorder`` writes and what ``ros2 bag record`` writes: mcap or sqlite3
storage, a bag directory or a bare storage file, with or without ``metadata.yaml``.  A
bag whose recorder was killed is read up to its last complete record: the mcap file then
lacks its summary and footer, so its complete records are copied into a temporary file
closed with a footer (what ``mcap recover`` does, without the index) and read from
there; a sqlite3 file that was never closed reads as committed, with a note.  Every
problem raises :class:`BagError`, whose message names the bag and what is wrong.
"""

from contextlib import closing, contextmanager, ExitStack
import os
import sqlite3
import struct
import tempfile

from rosbags.rosbag2 import Reader
import yaml

__all__ = ['BagError', 'MCAP_MAGIC', 'bag_messages', 'open_bag']

MCAP_MAGIC = b'\x89MCAP0\r\n'
_OP_CHUNK, _OP_DATA_END, _OP_FOOTER, _OP_MAX = 0x06, 0x0F, 0x02, 0x10


class BagError(Exception):
    """A bag cannot be read or lacks what the analysis needs; the message says what."""


def bag_messages(path, selections):
    """
    Yield (connection, timestamp [ns], raw) of each (reader, connections) pair, in order.

    ``selections``: the readers of ``open_bag(path)``, each with the connections wanted
    from it (none: that reader is skipped).  A record that cannot be read raises
    BagError naming the bag and how many messages were read before it; so does a topic
    of which fewer messages could be read than the bag's index lists (a damaged chunk
    is skipped by the reader, not reported), once every message has been yielded.
    """
    read = 0
    listed, found = {}, {}
    for reader, connections in selections:
        if not connections:
            continue
        for connection in connections:
            listed[connection.topic] = listed.get(connection.topic, 0) + connection.msgcount
        iterator = reader.messages(connections)
        while True:
            try:
                item = next(iterator, None)
            except Exception as error:  # ReaderError, struct.error, sqlite3 errors ...
                raise BagError(f'{path} is corrupt: {error} (after {read} good messages)') \
                    from None
            if item is None:
                break
            read += 1
            found[item[0].topic] = found.get(item[0].topic, 0) + 1
            yield item
    for topic in sorted(listed):
        if found.get(topic, 0) != listed[topic]:
            raise BagError(f'{path} is corrupt: its index lists {listed[topic]} messages on '
                           f'{topic}, {found.get(topic, 0)} could be read')


def _read_metadata(directory):
    """Return the parsed metadata.yaml of ``directory`` (or {} when absent or unreadable)."""
    path = os.path.join(directory, 'metadata.yaml')
    try:
        with open(path, encoding='utf-8') as stream:
            info = yaml.safe_load(stream)['rosbag2_bagfile_information']
        return info if isinstance(info, dict) else {}
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return {}


def _storage_files(directory, metadata):
    names = [os.path.basename(p) for p in metadata.get('relative_file_paths') or []]
    names = [n for n in names if os.path.isfile(os.path.join(directory, n))]
    if not names:
        names = sorted(n for n in os.listdir(directory) if n.endswith(('.mcap', '.db3')))
    return [os.path.join(directory, n) for n in names]


def _scan_mcap(path):
    """
    Find where the complete records of an mcap file end.

    Returns (end offset, chunk count).  Raises BagError if the file does not start like
    an mcap file or holds a record that cannot be one.
    """
    size = os.path.getsize(path)
    with open(path, 'rb') as stream:
        if stream.read(8) != MCAP_MAGIC:
            raise BagError(f'{path} is not an mcap file (its first bytes are not the mcap '
                           'magic)')
        position = end = 8
        chunks = 0
        while position + 9 <= size:
            stream.seek(position)
            op, length = struct.unpack('<BQ', stream.read(9))
            if op == 0 or op > _OP_MAX:
                raise BagError(f'{path} is corrupt: invalid mcap record 0x{op:02x} at byte '
                               f'{position}')
            record_end = position + 9 + length
            if record_end > size or op in (_OP_DATA_END, _OP_FOOTER):
                break
            chunks += op == _OP_CHUNK
            position = end = record_end
    return end, chunks


def _recover_mcap(path, directory):
    """Copy the complete records of a truncated mcap into ``directory`` and add a footer."""
    end, chunks = _scan_mcap(path)
    target = os.path.join(directory, os.path.basename(path))
    with open(path, 'rb') as source, open(target, 'wb') as sink:
        remaining = end
        while remaining:
            block = source.read(min(remaining, 1 << 20))
            sink.write(block)
            remaining -= len(block)
        # A footer without summary: readers then scan the data section in file order.
        sink.write(struct.pack('<BQQQI', _OP_FOOTER, 20, 0, 0, 0) + MCAP_MAGIC)
    return target, (f'{path} ends without its mcap summary (recorder killed?): read its '
                    f'{chunks} complete chunks, {end} of {os.path.getsize(path)} bytes')


def _open_reader(path, stack):
    reader = Reader(path)
    reader.open()
    stack.callback(reader.close)
    return reader


def _open_storage(path, stack, scratch):
    """Open one .mcap or .db3 file with rosbags' reader, recovering a truncated mcap."""
    try:
        return _open_reader(path, stack), ''
    except Exception as error:  # ReaderError, sqlite3.DatabaseError, struct.error ...
        first = error
    if not path.endswith('.mcap'):
        raise BagError(f'{path} is corrupt or truncated: {first}')
    target, note = _recover_mcap(path, scratch())
    try:
        return _open_reader(target, stack), note
    except Exception as error:
        raise BagError(f'{path} is corrupt or truncated: {first}; reading its complete '
                       f'records failed too: {error}') from None


def _sqlite_closed(path):
    """
    Return False for a .db3 whose writer never closed it (a killed recorder).

    The writer fills the ``metadata`` table at close (rosbag2 and rosbags alike), so an
    empty table, or a journal left beside the file, means it was not closed.  A file
    without that table (an older layout) counts as closed.
    """
    if os.path.exists(path + '-journal') or os.path.exists(path + '-wal'):
        return False
    try:
        with closing(sqlite3.connect(f'file:{path}?mode=ro', uri=True)) as db:
            if not db.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' "
                              "AND name = 'metadata'").fetchone():
                return True
            return db.execute('SELECT count(*) FROM metadata').fetchone()[0] > 0
    except sqlite3.Error:
        return True   # rosbags' reader opened it; this is only about the note


@contextmanager
def open_bag(path):
    """
    Open a bag directory or a bare storage file with rosbags' reader.

    Yields (readers, storage, custom_data, note): one reader per storage file (a
    compressed bag: one reader of the whole directory), 'mcap' or 'sqlite3', the
    metadata's custom_data, and a note when the bag was read without its metadata or
    recovered.  The storage files are read directly so that the counts are the stored
    ones even when metadata.yaml is missing or older than the data.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise BagError(f'{path}: no such bag (no file or directory by that name)')
    with ExitStack() as stack:
        scratch_dirs = []

        def scratch():
            if not scratch_dirs:
                scratch_dirs.append(stack.enter_context(
                    tempfile.TemporaryDirectory(prefix='cnf_fuzzy_bag_')))
            return scratch_dirs[0]

        notes, metadata = [], {}
        if os.path.isdir(path):
            metadata = _read_metadata(path)
            files = _storage_files(path, metadata)
            if not files:
                raise BagError(f'{path} is not a rosbag2 bag: it has no .mcap or .db3 '
                               'storage file' + ('' if metadata else ' and no metadata.yaml'))
            if not metadata:
                notes.append(f'{path} has no metadata.yaml (recorder killed?): read its '
                             'storage files directly')
        elif path.endswith(('.mcap', '.db3')):
            files = [path]
        else:
            raise BagError(f'{path} is not a rosbag2 bag: expected a bag directory or a '
                           '.mcap or .db3 storage file')
        if (metadata.get('compression_mode') or 'none').lower() != 'none':
            try:
                readers = [_open_reader(path, stack)]
            except Exception as error:
                raise BagError(f'{path}: cannot read the compressed bag: {error}') from None
        else:
            readers = []
            for name in files:
                reader, note = _open_storage(name, stack, scratch)
                readers.append(reader)
                notes += [note] if note else []
                if name.endswith('.db3') and not _sqlite_closed(name):
                    notes.append(f'{name} was not closed (recorder killed?): read its '
                                 'committed messages')
        storage = 'sqlite3' if files[0].endswith('.db3') else 'mcap'
        yield readers, storage, dict(metadata.get('custom_data') or {}), '; '.join(notes)
