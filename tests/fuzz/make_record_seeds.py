# Writes tests/fuzz/seeds/record/*.mat: small MAT 5 records in the layout of hscara's
# writer (src/io/mat.c) and item 2's damaged ones. usage: python3 make_record_seeds.py DIR
import struct, zlib, sys, os
out = sys.argv[1]
def pad(b): return b + b'\0' * ((8 - len(b) % 8) % 8)
def el(t, data):
    if len(data) <= 4 and t != 14:
        return struct.pack('<HH', t, len(data)) + data + b'\0' * (4 - len(data))
    return struct.pack('<II', t, len(data)) + pad(data)
def matrix(cls, dims, name, body):
    flags = el(6, struct.pack('<II', cls, 0))
    d = el(5, struct.pack('<%di' % len(dims), *dims))
    n = el(1, name.encode())
    inner = flags + d + n + body
    return struct.pack('<II', 14, len(inner)) + inner
def col(name, vals):
    return matrix(6, [len(vals), 1], name, el(9, struct.pack('<%dd' % len(vals), *vals)))
def char(name, text):
    body = el(16, text.encode()) if text else b''
    return matrix(4, [1, len(text)], name, body)
def struct_(name, fields):
    L = 64
    names = b''.join(f.encode().ljust(L, b'\0') for f, _ in fields)
    body = el(5, struct.pack('<i', L)) + el(1, names) + b''.join(char('', v) for _, v in fields)
    return matrix(2, [1, 1], name, body)
def header(n):
    t = ('hscara simulation record, %d variables' % n).encode().ljust(116, b' ')
    return t + b'\0' * 8 + struct.pack('<H', 0x0100) + b'IM'
def compressed(elem):
    z = zlib.compress(elem)
    return struct.pack('<II', 15, len(z)) + z
cols = [('t', [0.0, 1e-4, 2e-4]), ('theta1', [1.0471975511965976, 1.0471975511953389, 1.04719755119]),
        ('torque1', [0.0, 12.5, -3.25])]
units = [('t', 's'), ('theta1', 'rad'), ('torque1', 'N m')]
desc = [('t', 'time'), ('theta1', 'joint 1 angle'), ('torque1', 'joint 1 torque')]
chars = [('hscara_version', '0.2.0'), ('hscara_commit', 'seed'), ('command', 'hscara run rig-p2'),
         ('date_utc', '2026-12-23T00:00:00Z'), ('scenario_name', 'rig-p2'),
         ('scenario', 'format: 1\nplant:\n  supply_pressure_Pa: 14900000\n')]
def record(compress=False):
    vs = [col(n, v) for n, v in cols] + [struct_('units', units), struct_('descriptions', desc)] + \
         [char(n, t) for n, t in chars]
    if compress: vs = [compressed(v) for v in vs]
    return header(len(vs)) + b''.join(vs)
open(os.path.join(out, 'valid_record.mat'), 'wb').write(record())
open(os.path.join(out, 'valid_compressed.mat'), 'wb').write(record(True))
# a plain MAT file of another program: two columns, no provenance, MATLAB-style header
plain = [col('t', [0.0, 0.5, 1.0]), col('pa1', [1e5, 2e5, 3e5])]
h = b'MATLAB 5.0 MAT-file, Platform: GLNXA64'.ljust(116, b' ') + b'\0' * 8 + struct.pack('<H', 0x0100) + b'IM'
open(os.path.join(out, 'valid_plain.mat'), 'wb').write(h + b''.join(plain))
# item 2's defects
# the first field's dims: after the struct's name, field-name length and names
full = record()
# locate the units struct element and corrupt its first char field's column count
pos = 128; offs = []
while pos < len(full):
    t, n = struct.unpack('<II', full[pos:pos+8]); offs.append(pos); pos += 8 + n
u = offs[3]
q = u + 8
for _ in range(5):
    w0, w1 = struct.unpack('<II', full[q:q+8])
    q += 8 if w0 >> 16 else 8 + ((w1 + 7) & ~7)
dims = q + 8 + 16 + 8
assert struct.unpack('<ii', full[dims:dims+8]) == (1, 1)
bad = bytearray(full); bad[dims + 5] ^= 0x10
open(os.path.join(out, 'item02_unit_size_flipped.mat'), 'wb').write(bytes(bad))
open(os.path.join(out, 'item02_cut_inside.mat'), 'wb').write(full[:offs[1] + 40])
open(os.path.join(out, 'item02_cut_at_variable.mat'), 'wb').write(full[:offs[5]])
