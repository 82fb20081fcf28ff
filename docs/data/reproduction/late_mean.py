# Mean of the raw M over a fixed late window of drop [a, b] per variant and
# height, with the error from 4 block means (sd / 2).
import csv, sys, math
study, a, b = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
for v in sys.argv[4:]:
    data = list(csv.DictReader(open('%s/%s/mixing.csv' % (study, v))))
    cols = [c for c in data[0] if c.startswith('M_z')]
    out = []
    for col in cols:
        pts = [float(d[col]) for d in data if a <= float(d['drop']) <= b]
        n = len(pts) // 4
        means = [sum(pts[i*n:(i+1)*n]) / n for i in range(4)]
        mu = sum(means) / 4
        sd = math.sqrt(sum((m - mu) ** 2 for m in means) / 3)
        out.append('%s %.3f +- %.3f' % (col[3:], mu, sd / 2))
    print(v, ' | '.join(out))
