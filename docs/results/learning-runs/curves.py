import json,glob,os
print('| run | ' + ' | '.join(f'{i}-{i+49}' for i in range(0,400,50)) + ' |')
print('|---|' + '---|'*8)
for d in sorted(glob.glob('/tmp/exp/*_s[0-9]')):
    ms=[]
    for l in open(d+"/metrics.jsonl"):
        try: ms.append(json.loads(l))
        except Exception: pass
    cells=[]
    for i in range(0,400,50):
        ch=ms[i:i+50]
        cells.append(f"{100*sum(m['success'] for m in ch)/len(ch):.0f}%" if ch else '-')
    print(f"| {os.path.basename(d)} | " + ' | '.join(cells) + ' |')
